# DLSM Lab: the job server and the browser lab in one image.
#   docker build -t dlsm-lab .
#   docker run -p 8080:8080 -v dlsm-data:/data dlsm-lab
# Scale-out: run the same image as `worker --db postgres://…` next to `serve --db postgres://…`,
# all with the same /data volume (frames are files there).

# --- build: the server binary and the browser bundle -------------------------------------------
FROM rust:1-bookworm AS build
RUN apt-get update \
 && apt-get install -y --no-install-recommends nodejs npm \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
RUN cargo build --release -p dlsm-cli --bin dlsm
# The core in WebAssembly and the page's packages into web/ (scripts/build-web.sh).
RUN if [ -x scripts/build-web.sh ]; then DLSM_WEB_SKIP_NODE=1 scripts/build-web.sh; fi

# --- runtime: the binary, the web UI, a volume for the data directory --------------------------
FROM debian:bookworm-slim
RUN apt-get update \
 && apt-get install -y --no-install-recommends ca-certificates \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --system --create-home --home-dir /home/dlsm dlsm \
 && mkdir -p /data \
 && chown dlsm /data
COPY --from=build /src/target/release/dlsm /usr/local/bin/dlsm
COPY --from=build /src/web /srv/web
USER dlsm
WORKDIR /srv
VOLUME /data
EXPOSE 8080
ENTRYPOINT ["dlsm"]
CMD ["serve", "--addr", "0.0.0.0:8080", "--data-dir", "/data", "--web-dir", "/srv/web"]
