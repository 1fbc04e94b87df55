# An arm nobody has identified, read through encoder counts (use it after real_arm.yaml). The disturbance observer
# cannot use per-period accelerations from counts, so the controller checks link 2's own equation over each Stage-1a
# slide instead (control/slide_check.py, docs/real_arm.md). A move faults early with "unmodelled torque ... on link
# 2: identify the arm" when that equation lacks more than the margin c: a tilted base, a payload, a cable, and
# also link 2's viscous friction 20% off. Such moves would otherwise lose link 2 to a breakaway no count shows.
# Identify the arm (docs/identification.md) and adopt what identify writes; this file is then no longer needed.
underact2r_controller:
  ros__parameters:
    disturbance_limit: 0.02        # N m on link 2: recommended.yaml's margin c, what the method absorbs
