# Motive rigid bodies of the 5-link prototype: one per link, three markers each.
mocap:
  up_axis: y                   # Motive streams Y-up by default; z if it was set to Z-up
  rigid_bodies:                # link index along the chain (0-based) <- rigid body name and id
    - {link: 0, name: link_1, id: 1}
    - {link: 1, name: link_2, id: 2}
    - {link: 2, name: link_3, id: 3}
    - {link: 3, name: link_4, id: 4}
    - {link: 4, name: link_5, id: 5}
  pool:                        # the water the pool frame is calibrated to: origin at a corner,
    length: 4.01               # x along the long side [m]
    width: 1.51                # [m]
    water_depth: 0.06          # [m]
