"""HTTP routers of the IDE server, one per resource."""
