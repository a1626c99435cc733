"""swimmer_driver."""
