"""Viewers at the edge of the localizer (rerun recordings); nothing in the core imports them."""
