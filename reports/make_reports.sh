#!/bin/sh
# Regenerate the example reports in reports/ from the sample logs (one per log in sample_logs/;
# pose1.csv and pose1.mcap hold the same recording, so each stem is reported once, from its CSV
# when present). Run from anywhere:  sh reports/make_reports.sh
# Each reports/<stem>/ keeps report.html (self-contained), report.md + figures/, metrics.json
# and run.json; the bulky estimates.csv / estimates.mcap are not committed (rerun to get them).
set -e
cd "$(dirname "$0")/.."
TCPEST=${TCPEST:-tcpest}
PIPELINES=${PIPELINES:-all}
[ -d sample_logs ] || { echo "make_reports.sh: no sample_logs/ folder" >&2; exit 2; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
done_stems=""
for log in sample_logs/*.csv sample_logs/*.mcap; do
    [ -f "$log" ] || continue
    stem=$(basename "$log"); stem=${stem%.*}
    case " $done_stems " in *" $stem "*) continue ;; esac
    done_stems="$done_stems $stem"
    echo "report for $log -> reports/$stem/"
    "$TCPEST" run "$log" --pipelines "$PIPELINES" --out "$tmp/$stem" --report --quiet
    rm -rf "reports/$stem"
    mkdir -p "reports/$stem"
    for f in report.html report.md figures metrics.json run.json; do
        [ -e "$tmp/$stem/$f" ] && cp -r "$tmp/$stem/$f" "reports/$stem/"
    done
done
[ -n "$done_stems" ] || { echo "make_reports.sh: no logs in sample_logs/" >&2; exit 2; }
echo "done:$done_stems"
