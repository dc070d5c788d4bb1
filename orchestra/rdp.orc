; The default stroke library of the Robotic Drumming Prosthesis (thesis 5.2.1):
; a single hit, the preparation sigmoid, three families of multiple-bounce
; strokes at five dynamic levels, a constant-grip stroke and a pulse-sustained
; stroke.  A score gets this orchestra with `orchestra "rdp"` or with no
; orchestra line at all.

; Zildjian Maple Mini-ball (thesis Table 1) on a snare drum.
stick miniball  length=0.39m pivot=0.27m com=0.075m thumb=1cm mass=37.3g
drum  snare     height=7cm restitution=0.86

; The RDP's controller: 1 kHz position commands on a 12-bit encoder scale.
; direction=1: a positive angle (the stick lifted) is a count above zero.  The
; thesis does not give the axis sign; check it on the arm before it plays, and
; give direction=-1 if the motor counts the other way.
controller rdp  rate=1000Hz counts_per_rev=4096 zero=2048 direction=1 integer \
                min_angle=head max_angle=1.2rad max_speed=60rad/s max_accel=5000rad/s² \
                plant="rdp.plant.toml"  ; motor, belt and PID estimates for drumc preview

; One hit: dropped from level, restored right after the first impact (454 samples).
stroke single   stick=miniball drum=snare theta0=0rad length=454smp \
                restore=restore(target=0rad duration=0.3s after=1)

; Preparation: a sigmoid from the drumhead up to level.
stroke prep     model=sigmoid start=head end=0rad length=5000smp

; A template (names starting with _ are not playable): a free drop from rest,
; five seconds long, restored when the bounces die out.
stroke _drop    stick=miniball drum=snare omega0=0rad/s gravity=9.8m/s² length=5000smp

; Dynamic level = starting angle: pp starts below level, f well above it.
family gravity  pp..f from=_drop grip=0 theta0=[-0.20rad, -0.10rad, 0.05rad, 0.25rad, 0.50rad]

; Fig. 26: a light grip, a sudden firm squeeze, then light again.
family l2h      pp..f from=_drop theta0=[-0.20rad, -0.10rad, 0.05rad, 0.25rad, 0.50rad] \
                grip=curve(0s 10, 0.4s 10, 0.5s 150, 0.9s 150, 1s 20)

; Fig. 27: a firm squeeze released to nothing.
family h2l      pp..f from=_drop theta0=[-0.20rad, -0.10rad, 0.05rad, 0.25rad, 0.50rad] \
                grip=curve(0s 150, 0.5s 150, 0.55s 0)

; Fig. 25: a constant squeeze compresses the bounce in time.
stroke constant from=_drop theta0=0rad grip=100m/s²

; Fig. 28: finger pulses (square wave, 5 % duty, 0.4 s period, 189 m/s²) sustain the bounce.
stroke pulse    from=_drop theta0=0rad grip=pulse(period=0.4s duty=5% amp=189m/s²)
