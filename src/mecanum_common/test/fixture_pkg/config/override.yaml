retries: 4
