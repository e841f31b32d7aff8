openapi: 3.1.0
info:
  title: quadid
  version: 0.1.0
paths: {}
