"""Hardware in the loop: real-time pacing, the rig's packet protocol and the device link to a physical rig."""
