"""Who may command a session's robot: the session's command key and the tags it signs. Pure."""
