# RTHS through the actuator twin with normalised passivity control (MODEL.md §8, §10.3).
/**:
  ros__parameters:
    transfer:
      mode: lag
    npc:
      enabled: true
