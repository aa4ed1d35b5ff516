"""A constant-time-headway CACC, an external vehicle node for platoon_ros."""
