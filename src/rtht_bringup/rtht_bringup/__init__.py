"""Starting, recording and summarising hybrid tests: the rtht command, the recorder and the reference loop."""
