<!-- spot_ref: the twin of scenes/d3dspot.xml with the built-in `spot`:
     cutoff_angle = phi/2 = 30, beam_width = theta/2 = 15 (half angles), falloff linear
     in angle between them. Inside the inner cone and outside the outer one the two
     images agree. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="res" value="128"/>
    <default name="integrator" value="path"/>
    <default name="cutoff_angle" value="30"/>
    <default name="beam_width" value="15"/>

    <integrator type="$integrator">
        <integer name="max_depth" value="4"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="0, 2, 6" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <emitter type="spot">
        <transform name="to_world">
            <lookat origin="0, 4, 1" target="0, -1, 0" up="0, 0, 1"/>
        </transform>
        <rgb name="intensity" value="30, 30, 30"/>
        <float name="cutoff_angle" value="$cutoff_angle"/>
        <float name="beam_width" value="$beam_width"/>
    </emitter>

    <shape type="rectangle">
        <transform name="to_world">
            <scale value="4"/>
            <rotate x="1" angle="-90"/>
            <translate y="-1"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.6, 0.6, 0.6"/>
        </bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" value="0.8, -0.4, -0.5"/>
        <float name="radius" value="0.6"/>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.7, 0.3, 0.2"/>
        </bsdf>
    </shape>
</scene>
