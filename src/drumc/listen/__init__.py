"""Listening tests: export stimuli from a plan, analyse the listeners' answers.

Stages: ``plan`` (read and validate a plan file) → ``stimuli`` (load, render
and level-match the audio) → ``export`` (counterbalanced, shuffled participant
folders, playlists, response sheets, answer key); ``responses`` (read key and
answers) → ``analyze`` (figures and tests) → ``report`` (text).
"""
