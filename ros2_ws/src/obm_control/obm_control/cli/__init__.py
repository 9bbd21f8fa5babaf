"""The `obm` command (:mod:`obm_control.cli.main`): the verb table (:mod:`.registry`), the
argument parser and entry wrapper every command shares (:mod:`.args`) and the ros2cli-style verbs
on a running graph and on bags (:mod:`.node`, :mod:`.topic`, :mod:`.param`, :mod:`.bag`)."""
