"""The demo and the phase sweep: sessions run and analysed end to end. Pure."""
