#!/bin/bash
# gemini-small.sh BUILD OUT: run gemini-small.yaml with the Gemini teacher against the loopback
# fake (BUILD/tests/http/fake_vlm_server, BUILD/bin/plare), into the run folder OUT. Rerun to
# resume: the label store keeps every answer already received.
set -euo pipefail
build=$(realpath "$1") out=$2
here=$(dirname "$(realpath "$0")")
url_file=$(mktemp -u)
"$build/tests/http/fake_vlm_server" --url-file "$url_file" > "$out.server.log" 2>&1 &
server=$!
trap 'kill $server 2>/dev/null || true' EXIT
for _ in $(seq 100); do [ -f "$url_file" ] && break; sleep 0.1; done
key=$(sed -n 's/.*key \([^,]*\),.*/\1/p' "$out.server.log")
PLARE_VLM_BASE_URL=$(cat "$url_file") GEMINI_API_KEY=$key \
  "$build/bin/plare" run "$here/gemini-small.yaml" --out "$out" --quiet --json
kill -TERM $server
wait $server   # the fake's exit status: 1 if it saw a request it refuses
trap - EXIT
cat "$out.server.log"
rm -f "$url_file"
