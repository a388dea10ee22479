"""The server side: HTTP API, live events, 3D scene, simulated services and the CLI."""
