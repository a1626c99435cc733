# One MULTI frame as the servo driver wrote it to the serial port.

std_msgs/Header header            # stamp: when the frame was written
bool armed
string[] joint_names
float64[] commanded               # joint angles after limits and rate limits [rad]
uint16[] channels                 # the 16 channel values written, 11-bit (204 = -100%, 1024 = 0, 1843 = +100%)
uint32 sequence                   # frames written since start
