"""The gait generator's core: the schedule of the gait that runs and the commands that steer
it (set_gait, parameters, autostart, modulations, the servo lag lead). Pure."""
