# One image for all of TrustLab: `trustlab serve NAME` runs one service (compose runs
# memory, instructors, screen and agent from it), `trustlab experiment` the protocol.
# BASE is any Debian-like image with python3 (>= 3.11: tomllib) and its venv module;
# machines without a registry pass a local one (see tests/deploy/docker-engine.sh).
ARG BASE=python:3.11-slim
FROM ${BASE}

# Metadata and small steps come before the large dependency layer: with the vfs storage
# driver every step after it would copy the whole file system again.
ENV PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PATH=/opt/venv/bin:$PATH \
    NUMBA_CACHE_DIR=/tmp/numba \
    MPLCONFIGDIR=/tmp/matplotlib \
    TRUSTLAB_AGENT_DB=/data/agent.sqlite
RUN groupadd --gid 1000 trustlab \
 && useradd --uid 1000 --gid 1000 --create-home --shell /usr/sbin/nologin trustlab \
 && mkdir -p /data /work/results \
 && chown trustlab:trustlab /data /work /work/results
WORKDIR /work
VOLUME ["/data"]
ENTRYPOINT ["trustlab"]
CMD ["--help"]

# the dependencies, read from pyproject.toml alone, so that a change in the code does
# not reinstall them; `robot` brings qi for a real Pepper
COPY pyproject.toml /src/pyproject.toml
RUN python3 -m venv /opt/venv \
 && python -c "import tomllib; p = tomllib.load(open('/src/pyproject.toml', 'rb'))['project']; \
print('\n'.join(p['dependencies'] + p['optional-dependencies']['robot']))" > /tmp/requirements.txt \
 && pip install -r /tmp/requirements.txt \
 && rm /tmp/requirements.txt

# the package itself (.dockerignore lets only pyproject.toml, README.md and the code in)
COPY . /src
RUN pip install --no-deps /src && rm -rf /src
USER trustlab
