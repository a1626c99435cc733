"""swimmer_bringup."""
