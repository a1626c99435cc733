"""The one exception the NatNet codec raises."""


class NatNetError(ValueError):
    """A NatNet packet is truncated, corrupt or cannot be represented.

    The message says what was being read or written and at which byte offset of the packet.
    """
