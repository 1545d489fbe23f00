# PBR Lecture in a container: Debian (bookworm) with Mesa's llvmpipe for headless EGL; on a
# machine with an NVIDIA GPU and the NVIDIA Container Toolkit (`docker run --gpus all`), the
# toolkit mounts the driver's EGL library and glvnd picks it over Mesa (NVIDIA_DRIVER_CAPABILITIES
# below asks for the graphics libraries). Targets: lecture (default), redis, nginx (compose.yaml).
#
#   docker build -t pbr-lecture .            docker run -p 8000:8000 pbr-lecture
#   docker compose up                        (two servers, Redis, nginx on :8080; see compose.yaml)

# -- the front-end libraries, pinned by package-lock.json (npm ci), only to build the wheel --------
# (the exercise's editor: CodeMirror's modules bundled into one, as `make setup` does)
FROM node:20-bookworm-slim AS assets
WORKDIR /src
COPY package.json package-lock.json ./
COPY bundles bundles
RUN npm ci --no-audit --no-fund --loglevel=error && npm run --silent bundle

# -- the wheel (make dist: slides, shaders and the libraries inside the package) ----------------
FROM python:3.11-slim-bookworm AS wheel
WORKDIR /src
COPY pyproject.toml README.md constraints.txt ./
COPY lecture lecture
COPY shaders shaders
COPY slides slides
COPY --from=assets /src/node_modules node_modules
COPY tests/dist.py tests/dist.py
RUN python tests/dist.py --no-check --out /dist

# -- Debian's redis-server and nginx, for the several-server topology ----------------------------
FROM debian:bookworm-slim AS redis
RUN apt-get update && apt-get install -y --no-install-recommends redis-server && rm -rf /var/lib/apt/lists/*
USER redis
CMD ["redis-server", "--bind", "0.0.0.0", "--protected-mode", "no", "--save", "", "--appendonly", "no"]

FROM debian:bookworm-slim AS nginx
RUN apt-get update && apt-get install -y --no-install-recommends nginx && rm -rf /var/lib/apt/lists/*
COPY docker/nginx.conf /etc/nginx/nginx.conf
CMD ["nginx", "-g", "daemon off;"]

# -- the lecture server (last: the default target) ----------------------------------------------
FROM python:3.11-slim-bookworm AS lecture
RUN apt-get update && apt-get install -y --no-install-recommends \
      libegl1 libegl-mesa0 libgl1-mesa-dri libgles2 libglib2.0-0 libxrender1 libxext6 libx11-6 libgomp1 \
    && rm -rf /var/lib/apt/lists/*
COPY constraints.txt /tmp/constraints.txt
COPY --from=wheel /dist /tmp/dist
RUN pip install --no-cache-dir -c /tmp/constraints.txt /tmp/dist/*.whl && rm -rf /tmp/dist
ENV NVIDIA_VISIBLE_DEVICES=all NVIDIA_DRIVER_CAPABILITIES=graphics,utility,compute PYTHONUNBUFFERED=1
RUN useradd --create-home lecture
USER lecture
WORKDIR /home/lecture
EXPOSE 8000
HEALTHCHECK --interval=10s --timeout=3s --start-period=60s CMD python -c "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=2)"
# SIGTERM (docker stop) stops the server and its workers cleanly
CMD ["pbr-lecture", "serve", "--host", "0.0.0.0", "--port", "8000"]
