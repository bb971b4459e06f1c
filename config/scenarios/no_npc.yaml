# RTHS through the actuator twin without passivity control: oscillates (MODEL.md §10.2).
/**:
  ros__parameters:
    transfer:
      mode: lag
    npc:
      enabled: false
