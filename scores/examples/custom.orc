; A custom orchestra: the RDP library plus a heavier stick, a looser head and a few new strokes.
include "rdp"

stick heavy     from=miniball mass=50g com=8cm
drum  loose     from=snare restitution=0.7      ; a slacker head: less rebound

stroke thud     stick=heavy drum=loose theta0=0.3rad length=3s
family roll     pp..f from=thud theta0=-0.15rad..0.35rad grip=curve(0s 40, step 0.6s 120) \
                grip_scale=[0.5, 0.75, 1, 1.25, 1.5]
stroke glide    model=sigmoid start=0rad end=0.4rad length=800ms
stroke spring   model=oscillator stiffness=400 damping=2 equilibrium=0.2rad y0=0.4rad \
                constraint=head constraint_side=lower \
                restitution=0.4 hits=[0.5s 0.4rad, 1.2s 0.4rad] length=2s
