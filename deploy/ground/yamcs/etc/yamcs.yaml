# Yamcs server configuration for Fluxpin (rendered by deploy/ground/yamcs-ctl.sh: the
# @...@ placeholders become the ports and directories of one Yamcs instance).
# Loopback only: the HTTP server and the TC destination are pinned to 127.0.0.1
# (UdpTmDataLink binds every address in Yamcs 5.12; send it only loopback traffic).
services:
  - class: org.yamcs.http.HttpServer
    args:
      address: 127.0.0.1
      port: @HTTP_PORT@

instances:
  - fluxpin

# Not a secret: the server runs without security on loopback, for tests and a desk.
secretKey: fluxpin-local-only
