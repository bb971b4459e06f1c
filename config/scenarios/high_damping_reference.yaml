# The reference for high_damping: the same damping through the ideal transfer system (MODEL.md §10.5).
/**:
  ros__parameters:
    num:
      k_d: [200.0, 200.0, 5.0]
    transfer:
      mode: ideal
    npc:
      enabled: false
