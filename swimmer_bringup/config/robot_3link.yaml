# The 3-link prototype of swimmer_model/doc/model.md: foam ellipses, a = 15 cm, b = 7 cm, joint offset l = 17.5 cm.
robot:
  name: three_link_prototype
  base_link: 1                 # 0-based index of the body-frame link (the middle one)
  links:                       # semi-axes a (along the link), b, joint offset l [m]
    - {name: link_1, a: 0.15, b: 0.07, l: 0.175}
    - {name: link_2, a: 0.15, b: 0.07, l: 0.175}
    - {name: link_3, a: 0.15, b: 0.07, l: 0.175}
  joints:                      # joint j joins link j and link j+1; theta_j = beta_{j+1} - beta_j
    - {name: joint_1, lower: -1.2, upper: 1.2, max_rate: 6.0}   # [rad], [rad/s]
    - {name: joint_2, lower: -1.2, upper: 1.2, max_rate: 6.0}
  delta: 0.05                  # added-mass factor that fits the floating prototype
