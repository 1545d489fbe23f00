# The `make cluster` topology in containers: two lecture servers (classroom mode, one room) whose
# shared state is in Redis, behind nginx with sticky WebSockets. The presenter token is yours:
#   PBR_CLASSROOM_TOKEN=$(python3 -c 'import secrets; print(secrets.token_urlsafe(24))') docker compose up
# then open http://localhost:8080/#presenter=<token> (presenter) and http://localhost:8080/ (audience).
# With an NVIDIA GPU and the NVIDIA Container Toolkit, uncomment the `deploy` blocks.
x-lecture: &lecture
  build: {context: ., target: lecture}
  image: pbr-lecture
  command: ["pbr-lecture", "serve", "--classroom", "--host", "0.0.0.0", "--port", "8000"]
  environment:
    PBR_REDIS_URL: redis://redis:6379/0
    PBR_ROOM: lecture
    PBR_CLASSROOM_TOKEN: ${PBR_CLASSROOM_TOKEN:?set PBR_CLASSROOM_TOKEN (see the top of compose.yaml)}
    PBR_CLASSROOM_URL: ${PBR_CLASSROOM_URL:-http://localhost:8080/}
  depends_on: [redis]
  restart: unless-stopped
  # deploy: {resources: {reservations: {devices: [{driver: nvidia, count: 1, capabilities: [gpu, graphics]}]}}}

services:
  redis:
    build: {context: ., target: redis}
    image: pbr-lecture-redis
    restart: unless-stopped
  lecture-1: *lecture
  lecture-2: *lecture
  nginx:
    build: {context: ., target: nginx}
    image: pbr-lecture-nginx
    ports: ["8080:8080"]
    depends_on: [lecture-1, lecture-2]
    restart: unless-stopped
