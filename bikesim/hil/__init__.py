"""Hardware in the loop: real-time pacing, the rig's packet protocol and the device link,
a participant's controls in the loop, the operator's view and the virtual rig."""
