# mapper: targets are added by the modules in this folder.
