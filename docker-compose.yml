# TrustLab in containers, one per service, on the usual bridge network (services find
# each other by name). The same system on host networking: docker-compose.host.yml.
#
#   docker compose up -d                    memory, instructors, screen, agent (ports 8001-8004)
#   docker compose run --rm experiment      the study's protocol -> ./results/<timestamp>/
#   docker compose run --rm experiment --runs 1 --iterations 50
#   TRUSTLAB_AGENT_ROBOT=tcp://PEPPER_IP:9559 docker compose up -d     a real Pepper
#
# tests/deploy holds this file, docker-compose.host.yml and `trustlab up` to the same
# services, commands, ports, variables and healthchecks.

x-image: &image
  image: trustlab:latest
  build:
    context: .
    args:
      BASE: ${BASE:-python:3.11-slim}

# for every container: where each service is (the agent and the CLI need them all),
# and the shared token when one is set
x-env: &env
  TRUSTLAB_MEMORY_URL: http://memory:8001
  TRUSTLAB_INSTRUCTORS_URL: http://instructors:8002
  TRUSTLAB_SCREEN_URL: http://screen:8003
  TRUSTLAB_AGENT_URL: http://agent:8004
  TRUSTLAB_TOKEN: ${TRUSTLAB_TOKEN:-}

x-healthcheck: &healthcheck
  interval: 5s
  timeout: 5s
  retries: 5
  start_period: 60s

services:
  memory:
    <<: *image
    command: ["serve", "memory", "--host", "0.0.0.0", "--port", "8001", "--log-level", "warning"]
    ports: ["8001:8001"]
    environment:
      <<: *env
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8001/healthz', timeout=4)"]
    restart: unless-stopped

  instructors:
    <<: *image
    command: ["serve", "instructors", "--host", "0.0.0.0", "--port", "8002", "--log-level", "warning"]
    ports: ["8002:8002"]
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
    command: ["serve", "screen", "--host", "0.0.0.0", "--port", "8003", "--log-level", "warning"]
    ports: ["8003:8003"]
    environment:
      <<: *env
    healthcheck:
      <<: *healthcheck
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8003/healthz', timeout=4)"]
    restart: unless-stopped

  agent:
    <<: *image
    command: ["serve", "agent", "--host", "0.0.0.0", "--port", "8004", "--log-level", "warning"]
    ports: ["8004:8004"]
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

  # one-shot: `docker compose run --rm experiment [OPTIONS]` (options of `trustlab experiment`)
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
