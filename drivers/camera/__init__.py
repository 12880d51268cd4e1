"""Camera sources behind one interface: OpenCV capture (IEEE 1394 / V4L2), replay of image
files or a video. Frames are YUV (BT.601 studio range, 4:2:2 chroma shared by pixel pairs)."""
