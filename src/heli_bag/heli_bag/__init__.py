"""rosbag2 (Jazzy) compatible bags: storage (format, writer, reader, recover), recorder and player."""
