"""The team's WLAN layer on zenoh: keys, message schemas, node, inspection plugin."""
