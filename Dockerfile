# bilatune REST service: `docker build -t bilatune . && docker run -p 8000:8000 bilatune`
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    MPLBACKEND=Agg \
    BILATUNE_HOST=0.0.0.0 \
    BILATUNE_PORT=8000

WORKDIR /srv/bilatune

# Dependencies first (a layer that changes only with pyproject.toml), then the sources.
COPY pyproject.toml README.md ./
RUN python -c "import tomllib; d = tomllib.load(open('pyproject.toml', 'rb')); \
print('\n'.join(d['project']['dependencies']))" > /tmp/requirements.txt \
 && pip install --no-cache-dir -r /tmp/requirements.txt \
 && rm /tmp/requirements.txt

# The repository root is the package `bilatune` (pyproject.toml maps it and lists its
# subpackages: the one list). The sources are the build context, less what .dockerignore
# leaves out (tests, benchmarks, docs); `pip install .` installs what pyproject.toml lists.
# The C jets (solver/_jets_c.c, optional: without them the Python jets, the same bits) need a
# compiler for the build only: it leaves in the same layer. Debian's versions are not pinned
# (the slim image's mirror moves them).
COPY . ./
# hadolint ignore=DL3008
RUN apt-get update \
 && apt-get install -y --no-install-recommends gcc libc6-dev \
 && pip install --no-cache-dir --no-deps . \
 && python -c "from bilatune.solver import _llewellyn_jets_lean as L; assert L.COMPILED, 'C jets'" \
 && apt-get purge -y --auto-remove gcc libc6-dev \
 && rm -rf /var/lib/apt/lists/* \
 && groupadd --gid 10001 bilatune \
 && useradd --create-home --uid 10001 --gid 10001 --shell /usr/sbin/nologin bilatune

USER 10001:10001
EXPOSE 8000

HEALTHCHECK --interval=30s --timeout=5s --start-period=60s --retries=3 \
  CMD ["python", "-c", "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=4).status != 200)"]

# bilatune serve: uvicorn with the service's header/body/write timeouts and connection limit;
# jobs are stored in BILATUNE_DATA_DIR (mount a volume there to keep them across containers).
ENV BILATUNE_DATA_DIR=/home/bilatune/data
CMD ["python", "-m", "bilatune", "serve", "--host", "0.0.0.0", "--port", "8000"]
