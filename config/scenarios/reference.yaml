# Reference solution: the ideal transfer system (q' = q, F_m = F_IP), no NPC (MODEL.md §7).
/**:
  ros__parameters:
    transfer:
      mode: ideal
    npc:
      enabled: false
