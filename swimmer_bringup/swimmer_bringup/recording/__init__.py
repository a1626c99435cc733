"""The MCAP writer and replay timing. Pure."""
