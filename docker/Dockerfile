# uasnav: simulator and agent, headless, CPU rendering through EGL on Mesa (llvmpipe).
#   docker build -f docker/Dockerfile -t uasnav:cpu .
#   docker run --rm uasnav:cpu uasnav demo --out /home/uasnav/results/demo
# The install steps are the Makefile's `install` target, in the same order.
FROM python:3.11.11-slim-bookworm

ARG TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu

# Headless EGL (Mesa llvmpipe) for PyBullet's camera, and the runtime libraries of OpenCV/torch.
RUN apt-get update \
    && apt-get install -y --no-install-recommends \
        libegl1=1.6.0-1 \
        libegl-mesa0=22.3.6-1+deb12u2 \
        libgl1-mesa-dri=22.3.6-1+deb12u2 \
        libgl1=1.6.0-1 \
        libglib2.0-0=2.74.6-2+deb12u8 \
        libgomp1=12.2.0-14+deb12u1 \
    && rm -rf /var/lib/apt/lists/*

# Never run the simulator as root.
RUN useradd --create-home --uid 1000 --shell /bin/bash uasnav
USER 1000:1000
WORKDIR /home/uasnav/uasnav

ENV VIRTUAL_ENV=/home/uasnav/venv \
    PATH=/home/uasnav/venv/bin:$PATH \
    PIP_NO_CACHE_DIR=1 \
    PYTHONUNBUFFERED=1 \
    MPLBACKEND=Agg \
    UASNAV_CACHE=/home/uasnav/cache

COPY --chown=uasnav:uasnav pyproject.toml README.md ./
COPY --chown=uasnav:uasnav requirements ./requirements
COPY --chown=uasnav:uasnav src ./src

# Same steps as `make install`: venv, pip tooling (pinned here), torch's CPU build first, the package with the
# constraints, then MAVProxy without its GUI dependencies.
RUN python -m venv "$VIRTUAL_ENV" \
    && python -m pip install --quiet --upgrade pip==26.3 wheel==0.48.0 setuptools==84.2.1 \
    && python -m pip install --quiet --index-url "$TORCH_INDEX_URL" torch==2.13.0 \
    && python -m pip install --quiet -c requirements/constraints.txt -e ".[geo,learned,ray]" \
    && python -m pip install --quiet --no-deps MAVProxy==1.8.75

# MAVLink: 14540 (MAVSDK/offboard API), 14550 (ground station); camera MJPEG stream: 8080.
EXPOSE 14540/udp 14550/udp 8080/tcp

HEALTHCHECK --interval=30s --timeout=5s --retries=3 CMD ["python", "-c", "import uasnav"]

ENTRYPOINT []
CMD ["uasnav", "--help"]
