# The pedestal console next to the prototype.
#   PEDESTAL_TOKEN=$(openssl rand -hex 16) docker compose -f docker/compose.yaml up -d
# Without a board it runs the simulated pedestal. With the motor board on a USB serial port:
#   1. uncomment the `devices:` lines below (the host's device on the left),
#   2. set PEDESTAL_BOARD=serial (and PEDESTAL_SERIAL_PORT if it is not /dev/ttyUSB0).
# The dashboard is then on http://HOST:8000 (it asks for the token), the 3D view on :8080,
# Hamlib's rotctld listens on loopback only (its protocol has no authentication), so inside
# this bridged container it serves nobody; for Gpredict or rotctl on this host, replace
# `ports:` with `network_mode: host` (then the console's loopback is the host's).
name: pedestal

services:
  console:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: pedestal:latest
    restart: unless-stopped
    environment:
      PEDESTAL_TOKEN: ${PEDESTAL_TOKEN:?set PEDESTAL_TOKEN (8 characters or more)}
      PEDESTAL_BOARD: ${PEDESTAL_BOARD:-sim}
      PEDESTAL_SERIAL_PORT: ${PEDESTAL_SERIAL_PORT:-/dev/ttyUSB0}
    ports:
      - "8000:8000"
      - "8080:8080"
    volumes:
      - pedestal-data:/data
    # the service raises its priority (nice -10) when allowed; its motion process (the control
    # loop) asks for SCHED_FIFO priority 20 (PEDESTAL_MOTION_REALTIME_PRIORITY), which needs
    # the real-time limit as well
    cap_add:
      - SYS_NICE
    ulimits:
      rtprio: 50
      nofile: 65536
    # devices:
    #   - /dev/ttyUSB0:/dev/ttyUSB0
    healthcheck:
      test:
        - CMD
        - python
        - -c
        - "import os, urllib.request; urllib.request.urlopen(urllib.request.Request('http://127.0.0.1:8000/api/v1/health', headers={'Authorization': 'Bearer ' + os.environ['PEDESTAL_TOKEN']}), timeout=4)"
      interval: 15s
      timeout: 5s
      start_period: 60s
      retries: 3

volumes:
  pedestal-data:
