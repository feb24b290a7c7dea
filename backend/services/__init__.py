"""Services between the front doors (REST, WebSocket, rotctld, viser) and the control loop."""
