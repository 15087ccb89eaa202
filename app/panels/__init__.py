"""The control panel: one builder function per tab, each returning the tab's handles (like viser's examples).

Each `build_*_tab(gui, bench)` adds its controls to the current tab and binds them to the workbench;
each `refresh_*_tab(tab, bench)` brings its read-outs up to date.
"""
