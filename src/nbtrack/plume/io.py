def read_field(path): raise NotImplementedError
def write_field(f, path): raise NotImplementedError
