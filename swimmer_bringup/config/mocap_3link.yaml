# Motive rigid bodies of the 3-link prototype: one per link, three markers each.
mocap:
  pool:                        # the pool frame: z up, origin at a corner of the water, x along
    length: 4.01               # the long side; inner length along x [m]
    width: 1.51                # inner width along y [m]
  up_axis: y                   # Motive streams Y-up by default; z if it was set to Z-up
  rigid_bodies:                # link index along the chain (0-based) <- rigid body name and id
    - {link: 0, name: link_1, id: 1}
    - {link: 1, name: link_2, id: 2}
    - {link: 2, name: link_3, id: 3}
