"""The HTTP and WebSocket API under /api/v1: thin routes over the services (see deps.py)."""
