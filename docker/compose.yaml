# A SITL mission in two containers, the way a real drone is flown: the simulator (vehicle +
# camera) in one, the agent in the other, talking MAVLink over UDP and MJPEG over HTTP.
#
#   docker compose -f docker/compose.yaml up --build --abort-on-container-exit
#
# Results (the agent's results folder: result.json, navigation.json, camera.mp4, telemetry.tlog,
# trajectory.png) and the simulator's tlog / ground truth land in
# the `results` volume. Ports published on the host (loopback only) let QGroundControl or a
# browser watch: MAVLink GCS link udp 14550, camera http://127.0.0.1:8080/stream.mjpg.
name: uasnav-sitl

x-uasnav: &uasnav
  build:
    context: ..
    dockerfile: docker/Dockerfile
  image: uasnav:cpu
  volumes:
    - cache:/home/uasnav/cache
    - results:/home/uasnav/results

services:
  sim:
    <<: *uasnav
    # Builds the mission's world into the shared cache on first use, puts the vehicle over the
    # mission's start landmark and sends MAVLink to the agent service (PX4 ports).
    command:
      - python
      - -m
      - uasnav.missions.sim_process
      - --mission
      - residential-block
      - --bind
      - 0.0.0.0
      - --remote
      - agent
      - --api-port
      - "14540"
      - --gcs
      - --stream-port
      - "8080"
      - --log-dir
      - /home/uasnav/results/sim
    ports:
      - "127.0.0.1:8080:8080/tcp"
      - "127.0.0.1:18570:18570/udp"
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8080/status.json', timeout=2)"]
      interval: 5s
      timeout: 3s
      retries: 60
      start_period: 60s

  agent:
    <<: *uasnav
    depends_on:
      sim:
        condition: service_healthy
    # The real-drone command, pointed at the simulator container.
    command:
      - uasnav
      - -v
      - fly
      - --connect
      - udpin://0.0.0.0:14540
      - --camera
      - http://sim:8080/stream.mjpg
      - --mission
      - residential-block
      - --out
      - /home/uasnav/results/agent
    expose:
      - "14540/udp"

volumes:
  cache:
  results:
