# GPU learner: docker compose -f deploy/docker-compose.yml -f deploy/docker-compose.gpu.yml up
# Needs the NVIDIA container toolkit and an image staged on a GPU host (its CUDA torch).
services:
  learner:
    environment:
      L2E_SAC_DEVICE: cuda
    deploy:
      resources:
        reservations:
          devices:
            - driver: nvidia
              count: 1
              capabilities: [gpu]
