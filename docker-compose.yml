services:
  seamteach:
    build: .
    image: seamteach:latest
    command: ["seamteach", "serve", "--host", "0.0.0.0", "--api-port", "8000", "--viser-port", "8080"]
    ports:
      - "8000:8000"
      - "8080:8080"
    environment:
      SEAMTEACH_DATA_DIR: /data
    volumes:
      - seamteach-data:/data
    restart: unless-stopped

volumes:
  seamteach-data:
