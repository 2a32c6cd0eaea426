"""The view layer: the Rerun recording and its blueprint, the viewer processes, the paper-style
figures and which columns are plotted together. Reads records; imports the engine and below."""
