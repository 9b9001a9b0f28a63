<!-- d3dpoint: a Direct3D point light with attenuation 1 / (k0 + k1 d + k2 d^2) and a
     range, over a diffuse floor and sphere, rendered with `path`.
     mi_local scenes need the Python plugins: import mi_local; mi_local.register();
     mi.load_file("scenes/d3dpoint.xml", spp=16). -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="res" value="128"/>
    <default name="integrator" value="path"/>
    <default name="attenuation" value="1, 0.25, 0.25"/>
    <default name="range" value="6"/>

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

    <emitter type="d3dpoint">
        <point name="position" value="1, 3, 2"/>
        <rgb name="intensity" value="12, 11, 10"/>
        <string name="attenuation" value="$attenuation"/>
        <float name="range" value="$range"/>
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
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.7, 0.3, 0.2"/>
        </bsdf>
    </shape>
</scene>
