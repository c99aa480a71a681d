FROM python:3.11-slim
WORKDIR /app
COPY pyproject.toml README.md alembic.ini ./
COPY service service
COPY workers workers
COPY migrations migrations
COPY ontology ontology
RUN pip install --no-cache-dir .
ENV HERITAGE_DATA_DIR=/data
VOLUME /data
EXPOSE 8000
CMD ["heritage", "serve", "--host", "0.0.0.0", "--port", "8000"]
