# The 5-link prototype of swimmer_model/doc/model.md: a = 10 cm, b = 7 cm, joint offset l = 12.5 cm.
robot:
  name: five_link_prototype
  base_link: 2
  links:
    - {name: link_1, a: 0.10, b: 0.07, l: 0.125}
    - {name: link_2, a: 0.10, b: 0.07, l: 0.125}
    - {name: link_3, a: 0.10, b: 0.07, l: 0.125}
    - {name: link_4, a: 0.10, b: 0.07, l: 0.125}
    - {name: link_5, a: 0.10, b: 0.07, l: 0.125}
  joints:
    - {name: joint_1, lower: -1.0, upper: 1.0, max_rate: 6.0}
    - {name: joint_2, lower: -1.0, upper: 1.0, max_rate: 6.0}
    - {name: joint_3, lower: -1.0, upper: 1.0, max_rate: 6.0}
    - {name: joint_4, lower: -1.0, upper: 1.0, max_rate: 6.0}
  delta: 0.05
