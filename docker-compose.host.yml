# The same system as docker-compose.yml on the host's network: no bridge, no published
# ports, services talk over 127.0.0.1. For machines that allow no bridge network (see
# tests/deploy/docker-engine.sh), and beside a real Pepper on the lab network.
#
#   docker compose -f docker-compose.host.yml up -d
#   docker compose -f docker-compose.host.yml run --rm experiment [OPTIONS]
#   TRUSTLAB_HOST=0.0.0.0 ...      bind every interface (the kiosk page on another machine)
#
# Services, commands, ports, variables and healthchecks must match docker-compose.yml
# and `trustlab up` (tests/deploy checks it).

x-image: &image
  image: trustlab:latest
  build:
    context: .
    network: host
    args:
      BASE: ${BASE:-python:3.11-slim}
  network_mode: host

# for every container: where each service is (the agent and the CLI need them all),
# and the shared token when one is set
x-env: &env
  TRUSTLAB_MEMORY_URL: http://127.0.0.1:8001
  TRUSTLAB_INSTRUCTORS_URL: http://127.0.0.1:8002
  TRUSTLAB_SCREEN_URL: http://127.0.0.1:8003
  TRUSTLAB_AGENT_URL: http://127.0.0.1:8004
  TRUSTLAB_TOKEN: ${TRUSTLAB_TOKEN:-}

x-healthcheck: &healthcheck
  interval: 5s
  timeout: 5s
  retries: 5
  start_period: 60s

services:
  memory:
    <<: *image
    command: ["serve", "memory", "--host", "${TRUSTLAB_HOST:-127.0.0.1}", "--port", "8001", "--log-level", "warning"]
    environment:
      <<: *env
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8001/healthz', timeout=4)"]
    restart: unless-stopped

  instructors:
    <<: *image
    command: ["serve", "instructors", "--host", "${TRUSTLAB_HOST:-127.0.0.1}", "--port", "8002", "--log-level", "warning"]
    environment:
      <<: *env
      TRUSTLAB_INSTRUCTORS_CAREGIVER_DB: /data/caregivers.sqlite
    volumes:
      - instructors-data:/data
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8002/healthz', timeout=4)"]
    restart: unless-stopped
    depends_on:
      screen: {condition: service_healthy}

  screen:
    <<: *image
    command: ["serve", "screen", "--host", "${TRUSTLAB_HOST:-127.0.0.1}", "--port", "8003", "--log-level", "warning"]
    environment:
      <<: *env
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8003/healthz', timeout=4)"]
    restart: unless-stopped

  agent:
    <<: *image
    command: ["serve", "agent", "--host", "${TRUSTLAB_HOST:-127.0.0.1}", "--port", "8004", "--log-level", "warning"]
    environment:
      <<: *env
      TRUSTLAB_AGENT_DB: /data/agent.sqlite
      TRUSTLAB_AGENT_ROBOT: ${TRUSTLAB_AGENT_ROBOT:-sim}
    volumes:
      - agent-data:/data
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8004/healthz', timeout=4)"]
    restart: unless-stopped
    depends_on:
      memory: {condition: service_healthy}
      instructors: {condition: service_healthy}
      screen: {condition: service_healthy}

  experiment:
    <<: *image
    profiles: ["experiment"]
    entrypoint: ["trustlab", "experiment", "--robot", "${TRUSTLAB_AGENT_ROBOT:-sim}"]
    environment:
      <<: *env
    volumes:
      - ${TRUSTLAB_RESULTS:-./results}:/work/results
    restart: "no"
    depends_on:
      memory: {condition: service_healthy}
      instructors: {condition: service_healthy}
      screen: {condition: service_healthy}
      agent: {condition: service_healthy}

volumes:
  agent-data:
  instructors-data:
