"""What the participant sees: the scene stream the lockstep loop publishes, the server that
hands it to renderers over a WebSocket, and the built-in three.js view (docs/scene-protocol.md)."""
