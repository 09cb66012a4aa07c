"""Reading and writing files: the only part of celproxy that touches the file system."""
