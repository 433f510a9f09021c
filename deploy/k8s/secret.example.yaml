# The bearer tokens file (docs/service.md#tokens-file). Do not commit real tokens: create the
# Secret from a local file instead, e.g.
#   (umask 077; printf 'admin %s\nviewer %s\npublish %s alice\n' \
#      "$(openssl rand -hex 24)" "$(openssl rand -hex 24)" "$(openssl rand -hex 24)" > tokens)
#   kubectl -n posecast create secret generic posecast-tokens --from-file=tokens=tokens
# This manifest only shows the shape; its placeholder tokens are deliberately invalid (they
# contain spaces), so the server refuses to start if it is applied unchanged.
apiVersion: v1
kind: Secret
metadata:
  name: posecast-tokens
  namespace: posecast
type: Opaque
stringData:
  tokens: |
    # role    token                           actors
    admin     <openssl rand -hex 24>
    viewer    <openssl rand -hex 24>
    publish   <openssl rand -hex 24>          alice
