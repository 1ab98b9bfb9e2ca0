# mend::client — see ../shared/STYLE.md for what this module may depend on.
