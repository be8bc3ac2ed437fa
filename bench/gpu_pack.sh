# Bundle everything under $OUT into one $OUT/bundle.tgz (the device tool returns at most 8 files, 2 folders down).
# Files named in KEEP (space-separated, relative to $OUT) stay beside the bundle, e.g. large .npz trajectories.
O=${OUT:-/tmp/out}; cd $O || exit 1
tmp=$(mktemp -d); for k in $KEEP; do [ -f "$k" ] && mv "$k" $tmp/; done
tar czf /tmp/bundle.tgz . && rm -rf ./* && mv /tmp/bundle.tgz . && mv $tmp/* . 2>/dev/null; ls -la $O
