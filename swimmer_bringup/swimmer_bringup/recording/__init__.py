"""The recorder's and replay's cores: parameters, topic bookkeeping, file and metadata setup, replay
plan and timing. Pure."""
