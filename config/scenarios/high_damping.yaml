# Higher numerical damping, k_d,x = k_d,y = 200 N s/m, through the actuator twin, no NPC (MODEL.md §10.5).
/**:
  ros__parameters:
    num:
      k_d: [200.0, 200.0, 5.0]
    transfer:
      mode: lag
    npc:
      enabled: false
